<!-- A small Cornell-box-like scene in Mitsuba 3 XML. Its sensor is replaced by lenssim's camera. -->
<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75, 0.75, 0.72"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.65, 0.07, 0.05"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.12, 0.45, 0.09"/></bsdf>
    <shape type="rectangle">  <!-- floor -->
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">  <!-- ceiling -->
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">  <!-- back wall -->
        <transform name="to_world"><rotate y="1" angle="180"/><translate y="1" z="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">  <!-- left wall (+x) -->
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1" y="1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle">  <!-- right wall (-x) -->
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle">  <!-- light -->
        <transform name="to_world"><scale value="0.25"/><rotate x="1" angle="90"/><translate y="1.99"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="18, 15, 10"/></emitter>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.3" y="0.6" z="0.3"/><rotate y="1" angle="20"/><translate x="0.35" y="0.6" z="0.3"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.4" y="0.3" z="-0.2"/><float name="radius" value="0.3"/>
        <ref id="white"/>
    </shape>
</scene>
